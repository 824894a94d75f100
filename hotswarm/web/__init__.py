"""The browser explorer of `hotswarm serve`: a loopback HTTP server over JSON views of saved runs and live models."""
