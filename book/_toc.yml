format: jb-book
root: book/intro
parts:
  - caption: Chapters
    chapters:
      - file: notebooks/01_image_pipeline
      - file: notebooks/02_reward
  - caption: Reference
    chapters:
      - file: book/api
      - file: book/bibliography
