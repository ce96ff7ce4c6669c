"""Goal estimation: CTRV goal hypotheses and a batched IMM over them (numpy only)."""
