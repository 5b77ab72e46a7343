"""What every command shares: options, run folders, output files, tables, pyplot."""
