"""A run scored: the path error e_p (the paper's PEROR), the error peaks, the performance
index (PINDX) and the circular deviation term, sustained oscillation; compiled."""
