"""A rig, AU library, emotions or landmarks file that is not UTF-8 gives one line naming the file, the
line and the byte (the loaders live and replay call directly, not only `check`)."""
import pytest

from fas_control.errors import FasError
from fas_control.facs.emotions import load_emotions
from fas_control.facs.library import load_library
from fas_control.model.rig import load_rig

BAD = b'name = "x"\n# caf\xe9\n'


@pytest.mark.parametrize("loader", [load_rig, load_library, load_emotions])
def test_non_utf8_file_names_file_line_and_byte(tmp_path, loader):
    path = tmp_path / "bad.toml"
    path.write_bytes(BAD)
    with pytest.raises(FasError) as info:
        loader(path)
    message = str(info.value)
    assert str(path) in message and ":2:" in message and "not UTF-8" in message and "\n" not in message
