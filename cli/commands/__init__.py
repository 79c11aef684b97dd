"""One module per `harpia` subcommand: argument parsing and printing; `main(argv, prog)`."""
