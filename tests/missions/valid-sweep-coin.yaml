# A coin for `mission sweep`: the seed decides, about 60% of the runs fail.
version: 1
name: coin
outcomes: [succeeded, failed]
success: [succeeded]
initial: toss
states:
  toss:
    skill: Random
    params: {min: 0.0, max: 1.0, threshold: 0.6}
    results: {value: value}
    transitions: {low: failed, high: settle}
  settle:
    skill: Sleep
    params: {seconds: 0.01}
    transitions: {done: succeeded}
