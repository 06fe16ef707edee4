"""Pictures: offscreen MuJoCo renderings and matplotlib figures."""
