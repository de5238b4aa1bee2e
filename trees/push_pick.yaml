name: push-pick
description: >
  The paper's Push+Pick&Place executive with recovery. Perceive, plan one action (forearm push or
  pick-and-place) with the configured planner, execute it, rest (home after a pick, the push rest after a
  push), repeat until every object is in its goal region. After a pick that went as planned the next
  action is planned on its predicted table and started from the place, without resting or perceiving
  (planner.chain_picks; at most planner.max_chained_actions in a row, never to end the run).
  The root guards stop requests, the time budget and the robot's safety state (a protective stop or a
  lost link is waited out, then sorting resumes from a fresh perception). A failed action tries the
  next-best plan when nothing moved, else replans; a failed grasp is retried once, then the object is
  pushed instead; a push that lands far from its prediction is recorded and replanned; objects that stay
  missing are reported lost and the others sorted; every give-up is an Abort with a typed reason.
root:
  type: Sequence
  name: Executive
  memory: false                        # the guards are re-checked every tick
  children:
    - NotAborted                       # an Abort deep in a recovery branch ends the run here
    - NoStopRequested                  # FAILURE (abort stop-requested) preempts and cancels the motion
    - TimeBudgetLeft                   # FAILURE (abort time-budget)
    - type: Fallback
      name: Robot Ready Or Wait
      memory: false
      children:
        - RobotReady
        - type: Recovery               # a protective stop or lost link: the sorting branch below is
          params: {branch: resume-after-stop}   # preempted (its motion cancelled), the robot held
          child:
            type: WaitForRobot         # FAILURE after recovery.robot_wait_timeout_s (typed abort)
    - type: Fallback
      name: Sort
      memory: false                    # re-check "All Sorted?" every tick: SUCCESS ends the episode
      children:
        - AllSorted
        - type: SuccessIsRunning       # one finished step is not the end: loop
          name: Keep Sorting
          child:
            type: Sequence
            name: Sort Step
            children:
              - type: Fallback
                name: Budget Or Abort
                children:
                  - StepBudgetLeft
                  - type: Abort
                    params: {reason: step-budget}
              - type: Fallback
                name: Chain Or Look
                children:
                  - type: Sequence     # a pick that went as planned: plan the next action on its
                    name: Chain On The Prediction   # predicted table, from where it left the arm
                    children:
                      - PickWentAsPlanned
                      - PlanOnPrediction
                  - type: Sequence
                    name: Look
                    children:
                      - type: Sequence         # after a stop or a failure the arm may be anywhere: out
                        name: Clear The View   # of the camera's way first (no-ops at rest, nothing held)
                        children:
                          - type: Fallback     # a stop mid-carry leaves the object in the fingers
                            name: Set Down Anything Held
                            children:
                              - NothingHeld
                              - type: Recovery
                                params: {branch: finish-held-place}
                                child: PlaceHeldObject
                          - LiftClear
                          - Rest
                      - &perceive
                        type: Fallback
                        name: Perceive Or Recover
                        children:
                          - Perceive
                          - type: Recovery         # a bad frame, or one missing known objects: up to 2 more
                            params: {branch: perception-retry}
                            child:
                              type: Retry
                              name: Perceive Retry
                              params: {num_failures: 2}
                              child: {type: Perceive, name: Perceive Again}
                          - type: Sequence
                            name: Report Lost
                            children:
                              - ObjectsMissing
                              - type: Recovery
                                params: {branch: objects-lost}
                                child: AcceptLostObjects
                          - type: Abort
                            params: {reason: perception-failed}
                      - type: Fallback
                        name: Check Last Push
                        children:
                          - LastPushAsPredicted
                          - type: Recovery
                            params: {branch: push-off-prediction}
                            child: {type: Succeed, name: Replan From This View}
              - type: Fallback
                name: Give Up Or Go On
                children:
                  - type: Inverter     # left: only objects reported lost or marked unreachable
                    name: Objects Left To Try?
                    child: OnlyGivenUpLeft
                  - type: Abort
                    params: {reason: objects-given-up}
              - type: Fallback
                name: Done Or Act
                children:
                  - AllSorted
                  - type: Sequence
                    name: Act
                    children:
                      - type: Plan
                        params: {planner: push-pick}
                      - type: Fallback
                        name: Execute Or Recover
                        children:
                          - &execute
                            type: Fallback
                            name: Execute Action
                            children:
                              - &push_action
                                type: Sequence
                                name: Push Action
                                children:
                                  - type: IsAction
                                    params: {kind: push}
                                  - Approach
                                  - Push
                                  - Retract
                              - type: Sequence
                                name: Pick Action
                                children:
                                  - type: IsAction
                                    params: {kind: pick}
                                  - type: Fallback
                                    name: Pick Or Regrasp
                                    children:
                                      - PickAndPlace
                                      - type: Sequence
                                        name: Regrasp
                                        children:
                                          - type: LastFailureIs
                                            params: {kind: grasp}
                                          - type: Recovery
                                            params: {branch: regrasp}
                                            child:
                                              type: Sequence
                                              name: Regrasp Steps
                                              children:
                                                - LiftClear
                                                - Home
                                                - *perceive
                                                - type: Plan
                                                  params: {planner: push-pick, focus: pick}
                                                - PickAndPlace
                                      - type: Sequence
                                        name: Push Instead
                                        children:
                                          - type: LastFailureIs
                                            params: {kind: grasp}
                                          - type: Recovery
                                            params: {branch: push-instead}
                                            child:
                                              type: Sequence
                                              name: Push Instead Steps
                                              children:
                                                - LiftClear
                                                - Home
                                                - *perceive
                                                - type: Plan
                                                  params: {planner: push-pick, focus: push}
                                                - *push_action
                          - type: Sequence
                            name: Next Best Action
                            children:
                              - FailedBeforeMoving
                              - type: Recovery
                                params: {branch: next-best-action}
                                child:
                                  type: Sequence
                                  name: Next Best Steps
                                  children:
                                    - MarkActionFailed
                                    - type: Plan
                                      params: {planner: push-pick}
                                    - *execute
                          - type: Recovery
                            params: {branch: replan}
                            child:
                              type: Sequence
                              name: Lift And Replan
                              children:
                                - MarkActionFailed
                                - LiftClear
                      - type: Fallback   # chaining on: no trip to rest before the next action
                        name: Chain Or Rest
                        children:
                          - PickWentAsPlanned
                          - Rest
                  - type: Sequence     # failed actions are not banned for good: an IK failure or a
                    name: Retry Failed Actions   # slip is rarely the action's own fault
                    children:
                      - PlanningFailed
                      - ExcludedToRetry
                      - type: Recovery
                        params: {branch: retry-excluded}
                        child: RetryExcluded
                  - type: Sequence
                    name: Mark Unreachable Objects
                    children:
                      - PlanningFailed
                      - type: Recovery
                        params: {branch: objects-unreachable}
                        child: MarkUnreachable
