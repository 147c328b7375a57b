"""Monte Carlo campaigns of the offline closed loop (`rw-ros campaign`, issue 24).

`spec` reads and checks a campaign file, `draws` draws run k's values from (seed, k) alone and
applies them, `figures` runs one dispersed loop and computes its figures of merit, `engine` runs
a campaign's runs on Dask, `table` keeps the Parquet table, `summary` gives what a review reads.
Only `engine` imports Dask, and nothing here imports ROS.
"""
