"""The shooting fit of the plateau values (spec 4.7): one module per part of the fit."""
