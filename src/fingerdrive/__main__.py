from fingerdrive.cli import main

raise SystemExit(main())
