# One NAMO action with Clear's parameters set by the blackboard, to see
# each of its endings (tests/namo.rs sets `threshold`, `check_every` and
# `check_at_opening` with --set): with a huge threshold a static table
# stalls; without opening checks a free table's plan runs out (timeout).
version: 1
name: namo-clear
simulator: namo-exp1
blackboard:
  namo: {}
  threshold: 1.5
  check_every: 0.5
  check_at_opening: true
outcomes: [opened, unexpected_force, stalled, timeout, failed]
success: [opened, unexpected_force, stalled, timeout]
initial: plan
states:
  plan:
    skill: NamoPlan
    params: {store: $namo}
    results: {action: action, object: object, region: region}
    transitions: {planned: get_grasp_point, open: failed, no_plan: failed, link_lost: failed}
  get_grasp_point:
    skill: GetGraspPoint
    params: {object: $object, action: $action}
    results: {x: gx, y: gy, theta: gth}
    transitions: {found: nav, unreachable: failed, link_lost: failed}
  nav:
    skill: NavToPt
    params: {x: $gx, y: $gy, theta: $gth}
    transitions: {reached: grasp, no_path: failed, blocked: failed, link_lost: failed}
  grasp:
    skill: Grasp
    params: {object: $object, points: $action.grasp.points}
    results: {points: points}
    transitions: {grasped: clear, out_of_reach: failed, link_lost: failed}
  clear:
    skill: Clear
    params: {region: $region, action: $action, grasp: $points, threshold: $threshold, check_every: $check_every, check_at_opening: $check_at_opening}
    results: {recording: data}
    transitions:
      opened: opened
      probed: opened
      unexpected_force: unexpected_force
      stalled: stalled
      timeout: timeout
      link_lost: failed
