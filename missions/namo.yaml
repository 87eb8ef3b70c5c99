# Navigation Among Movable Obstacles with learned dynamic constraints
# (Scholz et al., Sections IV-V): the robot must get through a doorway that
# two tables block, and it does not know how their casters are set.
#
#   cargo run -- run missions/namo.yaml                    # Exp. 1 (namo-exp1)
#   cargo run -- run missions/namo.yaml --sim namo-exp2    # both tables free
#   cargo run -- run missions/namo.yaml --sim namo-exp3    # square static, long table free
#
# plan -> namo_action (the six subtasks of Fig. 5) -> plan ... -> go_to_goal
# once the goal's region is reachable. Inside a
# NAMO action, an unexpected force (or a stall, or a timeout) leads to
# UpdateModel, then Release, then a new plan: the whole NAMO-MDP when the
# object turned out static, only this object's manipulation otherwise (the
# paper's rotation of the long table about its locked wheel).
version: 1
name: namo
description: Clear a way through the doorway to the goal, learning the tables' constraints on the way.
simulator: namo-exp1

blackboard:
  namo: {}            # the belief store: beliefs and the planner's cache

outcomes: [reached, no_solution, failed, robot_lost]
success: [reached]
initial: plan

states:
  plan:
    description: NAMO-MDP on the current beliefs (Section IV-B)
    skill: NamoPlan
    params: {store: $namo}
    results: &planned
      store: namo
      action: action
      object: object
      kind: kind
      region: region
      goal: goal
      expected: expected
      searched: plan_searched
      planning_time: planning_time
    transitions: {planned: namo_action, open: go_to_goal, no_plan: no_solution, link_lost: robot_lost}

  namo_action:
    description: one NAMO action, the subtasks of Fig. 5 (Section V-C)
    machine:
      outcomes: [opened, replan, lost, failed]
      initial: get_grasp_point
      states:
        get_grasp_point:
          skill: GetGraspPoint
          params: {object: $object, action: $action}
          results: {x: grasp_x, y: grasp_y, theta: grasp_theta}
          transitions: {found: nav_to_pt, unreachable: failed, link_lost: lost}
        nav_to_pt:
          skill: NavToPt
          params: {x: $grasp_x, y: $grasp_y, theta: $grasp_theta}
          timeout: 120
          transitions: {reached: grasp, no_path: failed, blocked: failed, link_lost: lost, timeout: failed}
        grasp:
          skill: Grasp
          params: {object: $object, points: $action.grasp.points}
          results: {points: grasp_points}
          transitions: {grasped: clear, out_of_reach: failed, link_lost: lost}
        clear:
          skill: Clear
          params: {region: $region, action: $action, grasp: $grasp_points, threshold: 1.5}
          results: {recording: data, observed_reward: observed_reward}
          timeout: 120
          transitions:
            opened: release_opened
            probed: update_probed
            unexpected_force: update_model
            stalled: update_model
            timeout: update_model
            link_lost: lost
        update_model:
          skill: UpdateModel
          params: {data: $data, store: $namo, object: $object, probe: $action.probe}
          results: {store: namo, class: learned_class}
          transitions:
            static: release_replan
            fixed_point: release_replan_manipulation
            anisotropic: release_replan_manipulation
            unconstrained: release_replan_manipulation
        update_probed:
          description: a probe opened the way; what it showed updates the belief
          skill: UpdateModel
          params: {data: $data, store: $namo, object: $object, probe: $action.probe}
          results: {store: namo, class: learned_class}
          transitions:
            static: release_opened
            fixed_point: release_opened
            anisotropic: release_opened
            unconstrained: release_opened
        release_replan:
          skill: Release
          params: {object: $object}
          transitions: {released: replan, link_lost: lost}
        release_replan_manipulation:
          skill: Release
          params: {object: $object}
          transitions: {released: replan_manipulation, link_lost: lost}
        replan_manipulation:
          description: the same obstacle, a manipulation for what was learned
          skill: NamoPlan
          params: {store: $namo, only: $object}
          results: *planned
          transitions: {planned: get_grasp_point, open: opened, no_plan: replan, link_lost: lost}
        release_opened:
          skill: Release
          params: {object: $object}
          transitions: {released: opened, link_lost: lost}
    # An opening to the target region: plan again; the planner answers
    # `open` once the goal itself is reachable.
    transitions: {opened: plan, replan: plan, lost: robot_lost, failed: failed}

  go_to_goal:
    skill: NavToPt
    params: {x: $goal.x, y: $goal.y}
    results: {t: robot_time}
    timeout: 120
    transitions: {reached: reached, no_path: failed, blocked: failed, link_lost: robot_lost, timeout: failed}
