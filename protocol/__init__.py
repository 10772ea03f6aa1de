"""The compact serial protocol between the PC (companion) and the DUT (Zynq board or twin)."""
