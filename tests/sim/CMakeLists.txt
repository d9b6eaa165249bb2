# tests for src/sim
