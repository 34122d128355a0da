"""Vision: OpenCV blob extraction and the paper's visual state."""
