"""The ``breakups`` subcommands of the SPH/N-body chain: ``sph`` (:mod:`~sph.cli.run_sph`),
``impact`` (:mod:`~sph.cli.impact`) and ``sweep`` (:mod:`~sph.cli.sweep`)."""
