# GitLab `parallel:` runs the job N times with CI_NODE_INDEX (1-based) and CI_NODE_TOTAL,
# which `--shard auto` reads. Each node's outputs and summary are artifacts; the merge job
# checks that every manifest job ran once with every file's BLAKE3 as recorded.
stages: [bake, merge]

bake:
  stage: bake
  parallel: 8
  script:
    - iblbake batch pipeline.toml --shard auto --summary-dir summaries/
  artifacts:
    paths: [out/, summaries/]

merge:
  stage: merge
  needs: [bake]
  script:
    - iblbake batch pipeline.toml --merge summaries/
  artifacts:
    paths: [summaries/merged.json]
