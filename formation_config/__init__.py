"""Formation graphs: file format, validation, shape generators, editor commands, drawings."""
