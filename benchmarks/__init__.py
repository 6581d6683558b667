"""The project's benchmarks: ``./scripts/bench NAME [options]`` (``./scripts/bench --list``).

One module per benchmark (speed, rates, gaits, loop, video, orchestration, hosts, scheduler,
campaign_gain), each declaring its name, what it measures, roughly how long it takes, its
options and its run (read as a ``common.Benchmark``); ``cli`` registers them and is the
command line. Helpers written once: ``common`` (robots, trials, shared options, measuring),
``fake_workers`` (a fake backend of many workers), ``scheduler_costs`` and
``scheduler_profile`` (parts of the scheduler benchmark). Benchmarks print figures; none
asserts a timing.
"""
