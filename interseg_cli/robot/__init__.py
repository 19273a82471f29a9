"""interseg_cli.robot"""
