"""The DUT's software twin: PL vision pipeline, PS marker analysis and controller, firmware loop."""
