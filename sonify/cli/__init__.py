"""The command line: `sonify COMMAND ...`. One module per command; `main` parses and dispatches and
turns every user-fixable error into one line and exit status 2."""
