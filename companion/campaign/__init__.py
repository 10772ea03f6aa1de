"""Landing campaigns: many trials from the paper's start distribution, recorded as they finish."""
