"""The face: meshes, landmarks, the muscle and jaw model, the rig, the built-in head."""
