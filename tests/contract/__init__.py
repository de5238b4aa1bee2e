"""Contract tests every Driver implementation must pass (see test_driver_contract.py)."""
