"""Control logs: record takes (TakeWriter), read them back (read_take), import OpenFace CSV and
MIDI files as replay sources (open_take streams a log), export AU CSV and MIDI. The format is in docs/logs.md."""
from .format import FORMAT_NAME, FORMAT_VERSION, SUPPORTED_MAJOR, make_header
from .reader import open_take, read_source, read_take
from .take import FrameMark, Take, TakeFile
from .writer import TakeWriter, compress_file, write_take

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "SUPPORTED_MAJOR", "make_header", "Take", "TakeFile", "FrameMark",
           "read_take", "open_take", "read_source", "TakeWriter", "compress_file", "write_take"]
