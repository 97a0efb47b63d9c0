from sadp_lerobot.cli import main

raise SystemExit(main())
