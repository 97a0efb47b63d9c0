"""`python -m sadp_train` is the `sadp-train` command."""

from sadp_train.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
