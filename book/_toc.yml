format: jb-book
root: book/intro
parts:
  - caption: Chapters
    chapters:
      - file: notebooks/01_image_pipeline
      - file: notebooks/02_reward
      - file: notebooks/03_simulated_world
      - file: notebooks/04_behaviour_policy
      - file: notebooks/05_sfdqn
      - file: notebooks/06_learning_curves
      - file: notebooks/07_closed_loop
      - file: notebooks/08_deviations
      - file: notebooks/09_why_not_80
      - file: notebooks/10_conditions_map
      - file: notebooks/11_network_input
      - file: notebooks/12_real_sensor
  - caption: Appendix
    chapters:
      - file: notebooks/13_assumptions
      - file: notebooks/14_assumptions_learning
      - file: notebooks/15_rule_changes
  - caption: Reference
    chapters:
      - file: book/api
      - file: book/bibliography
