name: pick-chained
description: >
  The Pick&Place baseline with chained picks, for measuring how much of push-pick's gain comes from
  chaining rather than from pushing (benchmarks/chained_baseline.py): pick.yaml, except that after a pick
  that went as planned the next pick is planned on its predicted table and started from the place,
  without going home or perceiving (planner.chain_picks, at most planner.max_chained_actions in a row,
  never to end the run), as the push-pick tree does. Not the paper's baseline: that is pick.yaml.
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
                  - type: Sequence     # a pick that went as planned: plan the next pick on its
                    name: Chain On The Prediction   # predicted table, from where it left the arm
                    children:
                      - PickWentAsPlanned
                      - PlanOnPrediction
                  - type: Sequence
                    name: Look
                    children:
                      - type: Sequence         # after a stop or a failure the arm may be anywhere: out
                        name: Clear The View   # of the camera's way first (no-ops at home, nothing held)
                        children:
                          - type: Fallback     # a stop mid-carry leaves the object in the fingers
                            name: Set Down Anything Held
                            children:
                              - NothingHeld
                              - type: Recovery
                                params: {branch: finish-held-place}
                                child: PlaceHeldObject
                          - LiftClear
                          - Home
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
                        params: {planner: pick-only}
                      - type: Fallback
                        name: Execute Or Recover
                        children:
                          - &execute
                            type: Fallback
                            name: Execute Action
                            children:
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
                                                  params: {planner: pick-only, focus: pick}
                                                - PickAndPlace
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
                                      params: {planner: pick-only}
                                    - *execute
                          - type: Recovery
                            params: {branch: replan}
                            child:
                              type: Sequence
                              name: Lift And Replan
                              children:
                                - MarkActionFailed
                                - LiftClear
                      - type: Fallback   # chaining on: no trip home before the next pick
                        name: Chain Or Home
                        children:
                          - PickWentAsPlanned
                          - Home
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
