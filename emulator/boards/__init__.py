"""Board hardware models: each implements its firmware's HAL and calls its handlers."""
