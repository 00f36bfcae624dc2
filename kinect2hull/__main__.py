try:
    from .cli import main
except KeyboardInterrupt:  # Ctrl-C while starting: same exit code as in a command
    raise SystemExit(130) from None

main()
