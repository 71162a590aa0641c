from motionlog.cli import main

main()
