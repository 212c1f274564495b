"""Applications on top of the core and the ROS layer.

``gear-vib`` (:mod:`.cli`): ``main``; the live demo (:mod:`.demo`): ``Demo``; recordings
(:mod:`.recording`): ``Recording``, ``save_recording``, ``load_recording``; the indicator
report of a recording (:mod:`.report`): ``indicator_report``.
"""
from .._lazy import lazy_exports

_EXPORTS = {
    'main': 'cli',
    'Demo': 'demo',
    **dict.fromkeys(['Recording', 'save_recording', 'load_recording'], 'recording'),
    'indicator_report': 'report',
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
