"""PC / companion-computer side: flight-controller client, DUT link, landing session, campaigns."""
