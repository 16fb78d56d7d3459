from objnav.cli import main

main()
