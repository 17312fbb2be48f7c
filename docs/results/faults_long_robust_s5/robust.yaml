navigation:
  filter:
    improved:
      robust_update: true
