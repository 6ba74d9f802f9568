"""The limits of one run, checked before anything is written: how many trials and which seeds."""

# One run plans every trial up front (its scenes are drawn before anything is written): a million is
# days of CPU here and a few GB of plans, and a typo of many more would only eat memory.
MAX_TRIALS = 1_000_000
MAX_SEED = 2**63  # numpy's PCG64 takes any integer; records and logs keep a seed as a signed 64-bit one
