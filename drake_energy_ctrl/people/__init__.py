"""Layer 2: simulated people acting on the simulated robot: hands that guide (``hands``) and pushes (``pushes``)."""
