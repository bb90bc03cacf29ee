"""The mission file: presets, field types, legs, the schema, YAML 1.2 reading with positions, messages."""
