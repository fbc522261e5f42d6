"""The command line, for every user: pgbox-sim and its subcommands, and the live demo behind make demo."""
