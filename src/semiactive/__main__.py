from semiactive.cli.main import main

main()
