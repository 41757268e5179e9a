"""dedsctl: specify, verify and learn robot behaviour on a control basis.

Data flows one way: spec -> synthesis -> control basis runtime -> learning.
"""

__version__ = "0.1.0"
