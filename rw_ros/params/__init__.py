"""Parameters of every node, without ROS: specs, validation errors, params-file rules.

`specs`: the one parameter machinery (`Spec`, `ParamInfo`, `ParamTable`) all nodes and the
offline runs share; `errors`: `ParameterError` (`.name`, `.value`, `.allowed`) and
`ParamsFileError`; `loader`: ROS 2 params files read the way rcl reads them
(`read_params_file(path, node_fqn)`); `rw_ros.model.tables` reads one for a kind of node
(`read_node_params`, `load_config`), knowing every kind's parameters.
"""
