"""Vision (issue 6, paper §2.2 and §3.5): the simulated crop, the camera's rendered images and
crop row detection in them.

``crop``: the true rows and plants of a field. ``render``: what the row camera sees of them
(``appearance``: the soil and leaf textures; ``views``: the true row errors of a pose and the
poses to view from). ``detect``: εδ_img, εθ_img, Δt and a confidence from one image.
``camera_config``: camera.toml.
"""
