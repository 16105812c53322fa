from sb3_gae.cli import main

raise SystemExit(main())
