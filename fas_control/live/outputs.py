"""Where rendered frames go: moved to fas_control.outputs (one module per sink); kept for old imports."""
from fas_control.outputs.base import Output
from fas_control.outputs.preview import PreviewServer, strict_json
from fas_control.outputs.video import VideoOutput
from fas_control.outputs.window import WindowOutput

__all__ = ["Output", "PreviewServer", "VideoOutput", "WindowOutput", "strict_json"]
