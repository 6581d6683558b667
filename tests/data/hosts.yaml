# tiny.yaml with twice the learning: a run long enough (~30 s on 2 workers) to pull a host's
# cable out mid-run and plug it back in (tests/integration/test_hosts.py).
base: quick
name: hosts
evolution:
  population: 4
  offspring: 2
  generations: 2
learning:
  population: 4
  iterations: 4
trial:
  duration: 3.0
fitness:
  min_progress: 0.002
