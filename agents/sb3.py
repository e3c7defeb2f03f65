class SB3Policy: pass
