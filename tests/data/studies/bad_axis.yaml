# Test study with a config error on line 5 (an unknown parameter).
name: bad axis
axes:
  - {param: theta1, values: [0deg, 10deg]}
  - {param: delt2, values: [0deg]}
