from dock.cli import main

main()
