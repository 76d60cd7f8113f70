"""Command-line adapters: parse, call the core, turn its errors into exit codes."""
