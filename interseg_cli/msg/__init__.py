"""interseg_cli.msg"""
