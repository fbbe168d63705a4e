"""File formats at the edge of fabkit: the stacking file ``fabkit.stacking/1``."""

from fabkit.exchange.stacking_json import (
    FORMAT,
    dumps_stacking,
    load_stacking_dict,
    read_stacking,
    stacking_from_dict,
    stacking_to_dict,
    write_stacking,
)

__all__ = ["FORMAT", "dumps_stacking", "load_stacking_dict", "read_stacking",
           "stacking_from_dict", "stacking_to_dict", "write_stacking"]
