# Single-ball catch-and-return: the partner throws one ball at a time.
balls:
  count: 1
