"""User-facing errors: one line that says where and what."""


class FasError(Exception):
    """An error a user can fix; printed as one line without a traceback."""


class ConfigError(FasError):
    """A problem in a config file, located as `file:line: field: message`."""

    def __init__(self, path, line, field, message):
        self.path, self.line, self.field, self.message = str(path), line, field, message
        where = f"{self.path}:{line}" if line else self.path
        super().__init__(f"{where}: {field}: {message}" if field else f"{where}: {message}")


class ConfigErrors(FasError):
    """Several config problems at once (each a ConfigError)."""

    def __init__(self, errors):
        self.errors = list(errors)
        super().__init__("\n".join(str(e) for e in self.errors))
