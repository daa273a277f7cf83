"""ftc-stack: command line, scenario files, the offline loop and the process launcher."""
