import sys

try:
    from .cli import main
except KeyboardInterrupt:  # Ctrl-C before the CLI could take over its signals
    sys.exit(130)

sys.exit(main())
