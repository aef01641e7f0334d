"""The bundled mission files (installed as package data ``fmon.missions``)."""
